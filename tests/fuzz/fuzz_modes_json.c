/* fuzz_modes_json.c - libFuzzer target for modes.json, the file identify
 * writes and fit, diagnose and report read, through its typed reader
 * idf_modes_read (the JSON consumer of the stages after identify).
 *
 * Every input must either be refused with a code and a message naming the
 * file (the key too, but the reader's wording is not checked here), or give
 * modes whose frequencies and damping ratios are finite and positive, with
 * as many shape values as points; such a file written back through
 * idf_modes_write must read again, and writing that again must give the
 * same bytes.
 */
#include <complex.h>
#include <math.h>

#include "fuzz_common.h"
#include "identify.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char fzmj_dir[4096];

static void fzmj_cleanup(void)
{
    if (fzmj_dir[0])
        fz_remove_tree(fzmj_dir);
    fzmj_dir[0] = '\0';
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!fzmj_dir[0]) {
        fz_scratch(fzmj_dir, sizeof fzmj_dir, "modes_json");
        atexit(fzmj_cleanup);
    }
    const char *dir = fzmj_dir;
    char in[4200], out1[4200], out2[4200];
    fz_path(in, sizeof in, dir, "modes.json");
    fz_path(out1, sizeof out1, dir, "again.json");
    fz_path(out2, sizeof out2, dir, "again2.json");
    fz_write(in, data, size);
    idf_modes_file *m = NULL;
    ema_error err;
    ema_error_clear(&err);
    ema_status st = idf_modes_read(in, &m, &err);
    if (st != EMA_OK) {
        fz_check_failure(st, &err, 1);
        if (m)
            abort();
        return 0;
    }
    const idf_result *r = &m->res;
    if (r->nmode < 0 || r->no < 0 || r->ni < 0)
        abort();
    for (int i = 0; i < r->nmode; i++) {
        const idf_mode *md = &r->modes[i];
        if (!isfinite(md->freq_hz) || !(md->freq_hz > 0) || !isfinite(md->zeta) || !(md->zeta > 0))
            abort();
        for (int o = 0; o < r->no; o++)
            if (!isfinite(creal(md->shape[o])) || !isfinite(cimag(md->shape[o])))
                abort();
    }
    if (idf_modes_write(out1, m, &err) != EMA_OK) {
        /* only a value the writer refuses (non-finite) may stop it */
        fz_check_failure(err.code, &err, 1);
        idf_modes_free(m);
        return 0;
    }
    idf_modes_file *m2 = NULL;
    if (idf_modes_read(out1, &m2, &err) != EMA_OK || m2->res.nmode != r->nmode ||
        m2->res.no != r->no)
        abort();
    if (idf_modes_write(out2, m2, &err) != EMA_OK)
        abort();
    fz_same_files(out1, out2);
    idf_modes_free(m2);
    idf_modes_free(m);
    return 0;
}
