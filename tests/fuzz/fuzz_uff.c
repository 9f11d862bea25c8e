/* fuzz_uff.c - libFuzzer target for the UFF reader.
 *
 *   clang -g -O1 -fsanitize=fuzzer,address,undefined -D_GNU_SOURCE -Icommon \
 *       tests/fuzz/fuzz_uff.c common/uff.c common/uff_lex.c common/uff_read.c \
 *       common/uff_read_58.c common/uff_write.c \
 *       common/ema_error.c -lm -o fuzz_uff
 *   ./fuzz_uff tests/fuzz/corpus_uff
 *
 * Every input must either parse or fail with EMA_EFORMAT naming a line;
 * anything else (a crash, a read past the buffer, a leak, another status)
 * is a finding.  What parses is written again and must read back the same
 * number of datasets, which exercises the writers on hostile values too.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "uff.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    uff_file *f = NULL;
    ema_error err;
    ema_status st = uff_read_buffer("fuzz", data, size, &f, &err);
    if (st != EMA_OK) {
        if ((st != EMA_EFORMAT && st != EMA_ENOMEM) || f != NULL ||
            (st == EMA_EFORMAT && err.line < 1))
            abort();
        return 0;
    }
    char *text = NULL;
    size_t len = 0;
    FILE *fp = open_memstream(&text, &len);
    size_t written = 0;
    for (size_t i = 0; fp && i < uff_count(f); i++) {
        ema_status w = EMA_EARG;
        const uff_58 *r = uff_get_58(f, i);
        const uff_nodes *ns = uff_get_nodes(f, i);
        const uff_55 *m = uff_get_55(f, i);
        const uff_82 *t = uff_get_82(f, i);
        const uff_151 *h = uff_get_151(f, i);
        const uff_164 *u = uff_get_164(f, i);
        if (r)
            w = r->binary ? uff_write_58b(fp, "fuzz", r, r->byte_order, &err)
                          : uff_write_58(fp, "fuzz", r, &err);
        else if (ns)
            w = ns->dataset == 15 ? uff_write_15(fp, "fuzz", ns->node, (size_t)ns->nnode, &err)
                                  : uff_write_2411(fp, "fuzz", ns->node, (size_t)ns->nnode, &err);
        else if (m)
            w = uff_write_55(fp, "fuzz", m, &err);
        else if (t)
            w = uff_write_82(fp, "fuzz", t, &err);
        else if (h)
            w = uff_write_151(fp, "fuzz", h, &err);
        else if (u)
            w = uff_write_164(fp, "fuzz", u, &err);
        /* Values the file held may not fit the writer's fields (EMA_EARG,
         * EMA_ERANGE); those datasets are simply not written. */
        written += w == EMA_OK;
    }
    if (fp) {
        fclose(fp);
        uff_file *g = NULL;
        if (uff_read_buffer("rewritten", text, len, &g, &err) != EMA_OK || uff_count(g) != written)
            abort();
        uff_file_free(g);
    }
    free(text);
    uff_file_free(f);
    return 0;
}
